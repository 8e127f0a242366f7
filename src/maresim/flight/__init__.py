"""A mission flown: the loaded mission turned into the compiled loop's arrays, stepped or run whole, and
its result (the layer above the mission files and the report; see the README's layers)."""
