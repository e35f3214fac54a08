# field: recorder.view_height
recorder: {camera: overhead, view_height: 0}
