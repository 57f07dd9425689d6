"""What the routes call: each function one storage or core operation, returning schemas."""
