# field: recorder.eye
recorder: {camera: fixed, target: [0, 0, 0]}
