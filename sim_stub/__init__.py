"""The device side of every driver, in software, and the plant that moves it."""
