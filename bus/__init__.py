"""The shared vocabulary: message types, key expressions, codec and transports."""
