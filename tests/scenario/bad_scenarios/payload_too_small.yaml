# field: payload.size
payload: {mode: carry, size: [0.6, 0.6, 0.05]}
