"""Pictures: the off-screen renderer, movies and stills, matplotlib figures."""
