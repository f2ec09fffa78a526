"""The shipped domains: Blocksworld (PR2) and Kitchen (KUKA iiwa)."""

from kinotamp.domains.registry import DOMAINS, DomainSpec, Instance, get_domain

__all__ = ["DOMAINS", "DomainSpec", "Instance", "get_domain"]
