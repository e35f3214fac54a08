# field: rates.control_hz
rates: {physics_hz: 240, control_hz: 50}
