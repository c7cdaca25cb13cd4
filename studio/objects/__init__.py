"""The object catalogue and the grasp-to-object table: domain data, extensible by a user.

``catalogue()`` is the table in use (the shipped ``catalogue.json`` plus any files named in
``$STUDIO_OBJECTS``); ``load_catalogue(extra=path)`` builds one with your own file. The
layout of a catalogue file is documented in :mod:`studio.objects.catalogue`.
"""

from studio.objects.catalogue import ENV_VAR as ENV_VAR
from studio.objects.catalogue import OBJECT_DIMENSIONS as OBJECT_DIMENSIONS
from studio.objects.catalogue import OBJECT_KINDS as OBJECT_KINDS
from studio.objects.catalogue import Catalogue as Catalogue
from studio.objects.catalogue import Grasp as Grasp
from studio.objects.catalogue import GraspObject as GraspObject
from studio.objects.catalogue import MissingObjectError as MissingObjectError
from studio.objects.catalogue import PlacementRule as PlacementRule
from studio.objects.catalogue import catalogue as catalogue
from studio.objects.catalogue import grasp_by_label as grasp_by_label
from studio.objects.catalogue import grasp_labels as grasp_labels
from studio.objects.catalogue import load_catalogue as load_catalogue
from studio.objects.catalogue import missing_object as missing_object
from studio.objects.catalogue import reload_catalogue as reload_catalogue
from studio.objects.catalogue import shipped_catalogue as shipped_catalogue
