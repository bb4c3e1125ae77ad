"""Posture-based retargeting (Baek et al. 2003, section 4): the reference dance on the
player's body, keeping its intra-body contacts."""

from clonemotion.retarget.contacts import Contact, detect_contacts

__all__ = ["Contact", "detect_contacts"]
