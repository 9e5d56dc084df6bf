"""How an agent moves its robot: the :class:`~agent.drivers.base.Driver` protocol and its implementations."""
