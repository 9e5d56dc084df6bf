"""The contract net's roles as pure state machines: messages and a clock in, messages out.

No Zenoh and no threads here: :mod:`tendernet.agent.runtime` feeds them what arrives and sends
what they return, so they are unit-tested without a network.
"""
