"""One delivery's lifecycle (the paper's Figure 2), as a pure state machine both drivers share."""
