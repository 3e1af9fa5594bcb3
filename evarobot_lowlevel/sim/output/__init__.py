"""The simulator's bag output: a SimLog as the contract's messages (vectorised and plain), streamed or whole."""
