"""`umevo study`: the paper's study run through the service, and its report."""
