"""The REST API: routes, their dependencies, response models and the services they call."""
