# field: faults.0.type
faults: [{type: stal, robot: 0}]
