"""One module per `krr-assistant` sub-command, each with `add_parser` and `run`."""
