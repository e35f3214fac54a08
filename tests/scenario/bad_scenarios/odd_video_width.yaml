# field: recorder.width
recorder: {width: 641}
