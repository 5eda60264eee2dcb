"""What an SRDF says about end effectors (the collision part is in ``robots/pairs.py``)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

__all__ = ["end_effector_links"]


def end_effector_links(srdf: str | Path | None) -> tuple[str, ...]:
    """The link of each ``<end_effector>`` of an SRDF, in file order.

    MoveIt's setup assistant writes ``<end_effector name group parent_link>``: the end
    effector is the ``group`` (e.g. the hand and its fingers) attached to ``parent_link``.
    The link returned is the group's first ``<link>`` (the hand, which carries the tool
    frame), or ``parent_link`` when the group lists no links.

    Args:
      srdf: the SRDF file, or None.

    Returns:
      Link names (empty without an SRDF or end effectors).

    Raises:
      ValueError: the SRDF is not valid XML (the message names the file).
    """
    if srdf is None:
        return ()
    try:
        root = ET.parse(srdf).getroot()
    except ET.ParseError as e:
        raise ValueError(f"{srdf}: not valid XML: {e}") from None
    groups = {g.get("name"): [ln.get("name") for ln in g.findall("link")]
              for g in root.findall("group")}
    links = []
    for ee in root.findall("end_effector"):
        members = groups.get(ee.get("group"), [])
        link = members[0] if members else ee.get("parent_link")
        if link and link not in links:
            links.append(link)
    return tuple(links)
