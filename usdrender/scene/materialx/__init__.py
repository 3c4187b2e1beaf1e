"""MaterialX: .mtlx files read into USD, and MaterialX surfaces and node graphs translated to GLSL."""
