"""The one exception type whose message is the line a user sees: the file, then what is wrong."""


class HiscError(Exception):
    """A problem with an input the user can act on (bad file, bad argument)."""


def file_error(path, what: str) -> HiscError:
    return HiscError(f"{path}: {what}")
