"""The tiny second-edition study, run once for the tests that read it."""

from tests.study.tiny_study import tiny_study  # noqa: F401
