# field: rates.control_hz
rates: {control_hz: 0}
