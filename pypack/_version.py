"""The package version, written once: in meson.build, read by meson-python into the
package metadata, and from there here."""

from importlib.metadata import version

__version__ = version("pypack")
