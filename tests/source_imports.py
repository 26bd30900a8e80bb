"""What Python source files import: the manifest and layout tests' one reading of it."""
import ast
import sys


def imported_modules(paths, local=()):
    """Top-level names imported (absolutely) by ``paths``, without the standard library
    and the modules ``local`` (a test folder's helpers)."""
    found = set()
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module]
            else:
                continue
            found.update(name.split('.')[0] for name in names)
    return found - set(sys.stdlib_module_names) - set(local)
