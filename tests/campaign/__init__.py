"""The generated campaign: seeded valid scripts, run and classified (issue 9's targets).

- ``generator``: ``generate(seed, n, arm=...)`` writes scripts a user following
  docs/language.md would write (settings, contacts, forces, moves, structure);
- ``classify``: ``run_script`` runs one in-process through ``Session`` (and
  ``run_cli`` through ``python -m cosmos_lang.cli``) and names its outcome's class;
- ``test_campaign.py``: a small run in CI; ``bench/campaign.py``: the large one.
"""
