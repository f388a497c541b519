"""Tables and plots built from run data."""
