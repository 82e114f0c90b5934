"""Certification-style PDF reports rendered with Typst from result folders."""
