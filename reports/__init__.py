"""Human-readable renderings of networks and certificates for engineers and reviewers."""

from reports.network_summary import format_number, network_summary

__all__ = ["format_number", "network_summary"]
