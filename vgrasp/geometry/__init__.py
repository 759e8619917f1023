"""Meshes without physics: geometry-only hand–object contacts (python-fcl) and grasp candidates.

See ``docs/tuning.md``.
"""
from .fcl_contacts import (CONTACT_TOLERANCE_M, HandMeshContacts, LinkContact, finger_contacts_from_dict,
                           finger_contacts_to_dict)

__all__ = ["CONTACT_TOLERANCE_M", "HandMeshContacts", "LinkContact", "finger_contacts_from_dict",
           "finger_contacts_to_dict"]
