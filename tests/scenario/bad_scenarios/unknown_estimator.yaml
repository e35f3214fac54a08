# field: sensing.estimator
sensing: {estimator: kalman}
