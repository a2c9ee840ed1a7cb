"""The methods' display names and the order of Table I's columns: one table for the report, the
``amot-mj table`` command and the docs. It imports nothing, so light callers can read it."""

NAMES = {"fixed": "Fixed cameras", "greedy": "Greedy",
         "scripted": "Scripted (pair rule + midrange)", "maddpg": "MADDPG", "mappo": "MAPPO",
         "mappo_bc": "MAPPO + imitation", "hrl": "Ours (HRL)",
         "mappo_generalist": "MAPPO, generalist",
         "mappo_bc_generalist": "MAPPO + imitation, generalist",
         "hrl_generalist": "Ours (HRL), generalist",
         "hrl_bc": "HRL + imitation (variant)", "oracle": "Oracle (ceiling)",
         # diagnostics: where a remaining gap of the hierarchy lies
         "hrl-oracle-assign": "Oracle assignment + trained executors",
         "scripted-oracle-assign": "Oracle assignment + scripted tracker",
         "midrange-oracle-assign": "Oracle assignment + midrange tracker",
         "scripted-pair-assign": "best-angle pair rule + scripted tracker"}
ORDER = ("greedy", "scripted", "maddpg", "mappo", "mappo_bc", "hrl", "hrl_bc", "oracle")
# the diagnostic methods (`amot_mj.policies.diagnostic`): where a remaining gap of the hierarchy lies
DIAGNOSTICS = ("hrl-oracle-assign", "scripted-oracle-assign", "midrange-oracle-assign",
               "scripted-pair-assign")
