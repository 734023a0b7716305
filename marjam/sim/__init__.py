"""The simulator: the observation and state layouts, the compiled step kernel that composes the
physics slot by slot, and `BatchedSimulator`, many episodes stepped in one call."""
