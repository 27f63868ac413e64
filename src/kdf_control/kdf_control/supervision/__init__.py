"""The controller's decisions as plain classes (pure Python): the supervisor (modes, command
period, takeover, watchdog, trim gating) with the decisions it returns, the checks of its
inputs, its parameters, command shaping (saturation, dead band, rate limits) and the adaptive
trim."""
