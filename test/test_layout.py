"""The house rules a newcomer can rely on: small modules and functions, and type hints on the
public interface of every pure module (the folders outside nodes, ros, graph, bench, app)."""
import ast

from test_pure_modules import PACKAGES, ROS_FOLDERS, SRC

MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 80


def sources():
    for package in PACKAGES:
        yield from sorted((SRC / package / package).rglob('*.py'))


def functions(tree):
    """(qualified name, node, is public API) of every function and method."""
    def walk(body, prefix, public):
        for node in body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                api = public and (not node.name.startswith('_') or node.name == '__init__')
                yield f'{prefix}{node.name}', node, api
                yield from walk(node.body, f'{prefix}{node.name}.', False)
            elif isinstance(node, ast.ClassDef):
                public_class = public and not node.name.startswith('_')
                yield from walk(node.body, f'{prefix}{node.name}.', public_class)
    yield from walk(tree.body, '', True)


def is_pure(path):
    return not ROS_FOLDERS & set(path.relative_to(SRC).parts)


def test_modules_and_functions_are_small():
    too_long = []
    for path in sources():
        text = path.read_text()
        if len(text.splitlines()) > MAX_MODULE_LINES:
            too_long.append(f'{path.relative_to(SRC)}: {len(text.splitlines())} lines')
        for name, node, _ in functions(ast.parse(text)):
            length = node.end_lineno - node.lineno + 1
            if length > MAX_FUNCTION_LINES:
                too_long.append(f'{path.relative_to(SRC)}: {name} {length} lines')
    assert not too_long, '\n'.join(too_long)


def test_public_functions_of_pure_modules_have_type_hints():
    missing = []
    for path in filter(is_pure, sources()):
        for name, node, api in functions(ast.parse(path.read_text())):
            if not api:
                continue
            args = node.args
            positional = args.posonlyargs + args.args
            if positional and positional[0].arg in ('self', 'cls'):
                positional = positional[1:]
            every = positional + args.kwonlyargs + [a for a in (args.vararg, args.kwarg) if a]
            bare = [a.arg for a in every if a.annotation is None]
            if node.name != '__init__' and node.returns is None:
                bare.append('return')
            if bare:
                missing.append(f'{path.relative_to(SRC)}: {name} ({", ".join(bare)})')
    assert not missing, '\n'.join(missing)
