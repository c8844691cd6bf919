"""The asyncio runtime: dialog manager, delivery tasks, idle-time learning and the command line."""
