"""The P-log knowledge base on plingo: human knowledge, learned pr-atoms, model construction."""
