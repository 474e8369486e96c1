"""The stop signal that arrived while an executable was starting (no imports: the bottom layer).

`entry` records it before the heavy imports; `ros.runner.spin` reads it, since a
KeyboardInterrupt raised inside a weakref callback or a `__del__` during an import is printed as
"Exception ignored" and dropped.
"""
from typing import Optional

#: The signal number, or None.
stop_signal: Optional[int] = None
