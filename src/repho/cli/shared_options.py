"""Help texts of options that several commands take (kept here, import-light, so every command says the same)."""

INIT_HELP = ("pi_pre: a checkpoint (.pt of `repho train`, `repho recover` or `repho pretrain`), a prior file (.npz, "
             "`repho pretrain` writes one), or `prior` for the prior shipped with repho (cpu preset).")
"""The ``--init`` option's help (``repho train``, ``recover``, ``benchmark``, ``batch``)."""

METHODS_SET_HELP = ("Override one config value of every method, KEY=VALUE with a dotted key "
                    "(e.g. control.reach_surface=true); repeatable.")
"""The ``--set`` option's help (``repho benchmark``, ``batch``)."""
