"""Plant models: pure functions of (state, inputs, parameters)."""
