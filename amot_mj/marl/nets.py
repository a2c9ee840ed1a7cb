"""The networks of the MARL policies live in `amot_mj.policies.networks` (below the policies,
which load them without any training code); this name stays for existing imports."""

from amot_mj.policies.networks import BatchedActors, MADDPGPolicy, MAPPOActor, MAPPOPolicy, mlp

__all__ = ["BatchedActors", "MADDPGPolicy", "MAPPOActor", "MAPPOPolicy", "mlp"]
