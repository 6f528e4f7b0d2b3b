"""HTTP and websocket routes, thin: parse, call one service, return a public shape."""
