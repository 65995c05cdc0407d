"""Exceptions raised by hasel_identification. Each message says what was wrong and what is allowed."""


class IdentificationError(Exception):
    """Base class of every error hasel_identification raises on purpose."""


class DataError(IdentificationError, ValueError):
    """Recorded data cannot be used as given (base of the specific data errors)."""


class EmptyDataError(DataError):
    """A bag or file holds no samples (or too few to identify from)."""


class CorruptDataError(DataError):
    """A bag or file cannot be read: not a bag, truncated, undecodable messages."""


class TypeMismatchError(CorruptDataError):
    """A topic was recorded with another definition of its message type than the one that can
    decode it (the type hash recorded with the topic matches neither the definition stored in
    the bag nor this package's), or its definition lacks a field the reader needs.

    Attributes
    ----------
    topic, msgtype : str
    recorded_hash : str
        The RIHS01 hash recorded with the topic ("" when none was).
    """

    def __init__(self, message, topic="", msgtype="", recorded_hash=""):
        super().__init__(message)
        self.topic = topic
        self.msgtype = msgtype
        self.recorded_hash = recorded_hash


class MissingChannelError(DataError):
    """A topic, column or variable that the mapping names is not in the file.

    Attributes
    ----------
    missing : str
        The name that was asked for.
    available : list of str
        What the file holds instead.
    """

    def __init__(self, message, missing="", available=()):
        super().__init__(message)
        self.missing = missing
        self.available = list(available)


class NaNSampleError(DataError):
    """A channel has NaN or infinite samples (the message says where)."""


class NonMonotonicTimeError(DataError):
    """Time does not strictly increase (the message says where)."""


class UnitError(DataError):
    """A channel's magnitude does not fit its SI unit (e.g. a tip in mm, a voltage in kV)."""


class FitSpecError(IdentificationError, ValueError):
    """A fit specification names an unknown parameter, a bad bound or a bad initial value."""


class FitError(IdentificationError, RuntimeError):
    """The fit could not be carried out (e.g. the model failed at the initial guess)."""


class ModelMismatchError(FitError):
    """The model family cannot represent the record: the residual stays large and structured."""


class PlausibilityError(ModelMismatchError):
    """The fit needs a parameter outside its physically plausible range (the message says which, and why).

    Attributes
    ----------
    entries : list of (name, value, (low, high, unit, reason))
    """

    def __init__(self, message, entries=()):
        super().__init__(message)
        self.entries = list(entries)
