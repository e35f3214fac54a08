# field: recorder.video
recorder: {video: maybe}
