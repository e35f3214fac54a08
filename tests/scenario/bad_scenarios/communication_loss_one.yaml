# field: communication.loss
communication: {loss: 1.0}
