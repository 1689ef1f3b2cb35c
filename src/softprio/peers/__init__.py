"""Peer controllers run on softprio's scenes for side-by-side measurements (``--method pink``)."""
