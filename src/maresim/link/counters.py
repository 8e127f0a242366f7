"""What a link counts of the commands it was given: every one, so that a client's garbage, a burst that overflows
the queue, or commands after the end are seen in numbers (a codec's own counts, of packets, sit beside them)."""

from __future__ import annotations

import dataclasses

from .commands import REFUSALS


@dataclasses.dataclass(slots=True)
class LinkCounters:
    """``received``: commands given to the link; ``accepted``: queued for the plant; ``refused``: by reason
    (commands.REFUSALS), never queued; ``dropped``: accepted, then discarded unflown because the queue was full
    (the oldest goes); ``after_end``: given once the run had ended; ``applied``: reached the plant at a tick."""

    received: int = 0
    accepted: int = 0
    refused: dict[str, int] = dataclasses.field(default_factory=lambda: dict.fromkeys(REFUSALS, 0))
    dropped: int = 0
    after_end: int = 0
    applied: int = 0

    @property
    def garbage(self) -> int:
        """Commands refused, whatever the reason."""
        return sum(self.refused.values())

    def as_dict(self) -> dict:
        """The counts as plain numbers (for a summary or a codec's status message)."""
        return {"received": self.received, "accepted": self.accepted, "refused": dict(self.refused),
                "dropped": self.dropped, "after_end": self.after_end, "applied": self.applied}
