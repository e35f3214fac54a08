# field: sensing.position_noise
sensing: {position_noise: -0.1}
