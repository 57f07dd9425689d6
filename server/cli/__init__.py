"""The `umevo` command line."""
