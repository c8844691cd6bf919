"""Speech: audio in and out, voice activity detection, recognisers, synthesis, text front end."""
