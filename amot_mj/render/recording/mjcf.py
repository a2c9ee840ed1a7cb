"""A recording's MJCF, checked before MuJoCo compiles it (`check_mjcf`): no file, include or
generator element, and what makes MuJoCo allocate beyond the text's own size bounded
(`MJCF_LIMITS`)."""

from __future__ import annotations

from amot_mj.errors import FileFormatError

MJCF_LIMITS = {"elements": 100_000, "bodies": 2_000, "hfield_cells": 2 ** 20,
               "texture_pixels": 2 ** 22, "textures_pixels": 2 ** 23, "mesh_numbers": 2 ** 20,
               "size_memory": 64 * 2 ** 20, "size_int": 10 ** 6, "offscreen": (1920, 1080),
               "shadowsize": 8192, "offsamples": 16}
MJCF_REFUSED = ("include", "replicate", "composite", "flexcomp", "plugin", "extension",
                "instance", "skin", "flex", "model", "attach")


def _mem_bytes(text: str) -> float:
    """MuJoCo's ``<size memory="...">`` (bytes, with K/M/G/T suffixes) as a number."""
    t = text.strip()
    scale = {"K": 2 ** 10, "M": 2 ** 20, "G": 2 ** 30, "T": 2 ** 40}.get(t[-1:].upper(), 1)
    return float(t[:-1] if scale != 1 else t) * scale


def check_mjcf(xml: str, where: str = "MJCF") -> None:
    """Bound what the XML makes MuJoCo allocate, before it compiles it: no DTD or entity, no
    file, include or generator element (`MJCF_REFUSED`), and the counts and sizes of
    `MJCF_LIMITS` (elements, bodies, heightfield cells, texture pixels, mesh numbers, the
    ``<size>`` arena and the offscreen buffer).

    Args:
        xml: The MJCF text.
        where: What the XML is, to name it in errors (e.g. ``"its XML"``).

    Raises:
        FileFormatError: The XML is not well-formed, or has a refused element or a count or
            size beyond the limits (the message names it); a ValueError too.
    """
    import xml.etree.ElementTree as ET

    L = MJCF_LIMITS
    if "<!DOCTYPE" in xml or "<!ENTITY" in xml:
        raise FileFormatError(f"{where} has a DTD or an entity; MJCF needs neither")
    try:
        root = ET.fromstring(xml)
    except ET.ParseError as err:
        raise FileFormatError(f"{where} does not compile (not well-formed XML: {err})") from None

    def num(el, attr, default=0.0):
        try:
            return float(el.get(attr, default))
        except ValueError:
            raise FileFormatError(f"{where}: <{el.tag} {attr}={el.get(attr)!r}> is not a number") \
                from None

    count = bodies = tex_total = 0
    for el in root.iter():
        count += 1
        if count > L["elements"]:
            raise FileFormatError(f"{where} has more than {L['elements']} elements")
        tag = el.tag
        if tag in MJCF_REFUSED:
            raise FileFormatError(f"{where} has a <{tag}> element; a recording's MJCF is compiled "
                                  "and self-contained")
        for attr in ("file", "meshdir", "texturedir", "assetdir", "fileright", "fileleft",
                     "fileup", "filedown", "filefront", "fileback"):
            if attr in el.attrib:
                raise FileFormatError(f"{where}: <{tag} {attr}=...> reads a file; a recording's "
                                      "MJCF is self-contained")
        if tag == "body":
            bodies += 1
            if bodies > L["bodies"]:
                raise FileFormatError(f"{where} has more than {L['bodies']} bodies")
        elif tag == "hfield":
            cells = num(el, "nrow") * num(el, "ncol")
            if cells > L["hfield_cells"]:
                raise FileFormatError(f"{where}: hfield {el.get('name')!r} has {cells:.0f} cells, "
                                      f"more than {L['hfield_cells']}")
        elif tag == "texture":
            faces = 6 if el.get("type") in ("cube", "skybox") else 1
            px = num(el, "width") * max(num(el, "height"), 1.0) * faces
            tex_total += px
            if px > L["texture_pixels"]:
                raise FileFormatError(f"{where}: texture {el.get('name')!r} of "
                                      f"{el.get('width')} x {el.get('height')} pixels"
                                      f"{' x 6 faces' if faces == 6 else ''} is beyond the "
                                      f"{L['texture_pixels']}-pixel limit")
            if tex_total > L["textures_pixels"]:
                raise FileFormatError(f"{where}: its textures hold {tex_total:.0f} pixels up to "
                                      f"texture {el.get('name')!r}, beyond the "
                                      f"{L['textures_pixels']}-pixel limit on all textures")
        elif tag == "mesh":
            if "builtin" in el.attrib:
                raise FileFormatError(f"{where}: mesh {el.get('name')!r} is generated (builtin); a "
                                      "recording's meshes are explicit")
            numbers = sum(len(el.get(a, "").split()) for a in ("vertex", "face", "normal",
                                                               "texcoord"))
            if numbers > L["mesh_numbers"]:
                raise FileFormatError(f"{where}: mesh {el.get('name')!r} has {numbers} numbers, "
                                      f"more than {L['mesh_numbers']}")
        elif tag == "size":
            for attr, value in el.attrib.items():
                if attr == "memory":
                    try:
                        big = _mem_bytes(value) > L["size_memory"]
                    except ValueError:
                        raise FileFormatError(f"{where}: <size memory={value!r}> is not a size") \
                            from None
                    if big:
                        raise FileFormatError(f"{where}: <size memory={value!r}> is more than "
                                              f"{L['size_memory']} bytes")
                elif num(el, attr) > L["size_int"]:
                    raise FileFormatError(f"{where}: <size {attr}={value!r}> is more than "
                                          f"{L['size_int']}")
        elif tag == "global":
            w, h = L["offscreen"]
            if num(el, "offwidth") > w or num(el, "offheight") > h:
                raise FileFormatError(f"{where}: offscreen buffer {el.get('offwidth')} x "
                                      f"{el.get('offheight')} is beyond {w} x {h}")
        elif tag == "quality":
            if num(el, "shadowsize") > L["shadowsize"] or num(el, "offsamples") > L["offsamples"]:
                raise FileFormatError(f"{where}: <quality> shadowsize or offsamples beyond "
                                      f"{L['shadowsize']} / {L['offsamples']}")
