"""The error every module raises for a bad scene (re-exported by :mod:`woven_nlp.scene`)."""


class SceneError(ValueError):
    """A scene that cannot be made: the message names the offending key."""
