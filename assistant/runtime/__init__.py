"""The asyncio runtime behind `krr-assistant run`.

One TaskGroup joins speech, dialog, reasoning, idle-time learning and navigation over the bus,
plus the simulator process.
"""
