"""turni_lab: the ``turni`` command line (:mod:`turni_lab.cli`) and the thesis's experiments
(:mod:`turni_lab.experiments`), in one package with a name no other project installs."""
