"""The domain catalogue: shipped domain folders (Blocksworld on the PR2, Kitchen on the KUKA iiwa,
...), installed ones (entry point group ``kinotamp.domains``) and a user's folder."""

from kinotamp.domains.registry import DOMAINS, DomainSpec, Instance, catalogue, get_domain, load_domain_dir

__all__ = ["DOMAINS", "DomainSpec", "Instance", "catalogue", "get_domain", "load_domain_dir"]
