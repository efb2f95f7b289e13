"""The bundled scenarios, installed as the package data of ``smsi.ssp`` (one folder per experiment of
the paper, each a SystemStructure.ssd and its .ssv files); orchestrate/scenarios.py reads them with
importlib.resources, so they are found wherever the package is installed (a venv, ``pip install
--user``, any prefix). ``make_scenarios.py`` writes them."""
