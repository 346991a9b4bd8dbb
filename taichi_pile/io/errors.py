"""RunError: the one error of reading and writing a run's files. It sits at the bottom of the
package, with io/atomic.py, which raises it for a file system that cannot take a file (a full
disk); io/snapshot.py and everything above import it from there."""


class RunError(ValueError):
    """A run directory or frame file is missing, incomplete or corrupt, or cannot be written.
    The message names the file."""
