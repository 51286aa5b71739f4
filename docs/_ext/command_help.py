"""``{command-help}``: every command's ``--help``, as ``crater-infer`` prints it (read from
its parser, so the page cannot fall behind the options), and its exit statuses."""

import os

from docutils import nodes
from sphinx.util.docutils import SphinxDirective


class CommandHelp(SphinxDirective):
    def run(self):
        os.environ["COLUMNS"] = "88"  # argparse wraps to it
        from crater_infer.cli import status
        from crater_infer.cli.main import COMMANDS, build_parser

        parser = build_parser()
        commands = next(a for a in parser._actions if a.dest == "command").choices
        out = []
        for name in COMMANDS:
            section = nodes.section(ids=[f"crater-infer-{name}"])
            section += nodes.title(text=f"crater-infer {name}")
            block = nodes.literal_block(text=commands[name].format_help())
            block["language"] = "text"
            section += block
            out.append(section)
        codes = nodes.section(ids=["exit-statuses"])
        codes += nodes.title(text="Exit statuses")
        rows = nodes.bullet_list()
        for code, meaning in status.MEANINGS.items():
            item = nodes.list_item()
            item += nodes.paragraph(text=f"{code}: {meaning}")
            rows += item
        codes += rows
        return [codes, *out]


def setup(app):
    app.add_directive("command-help", CommandHelp)
    return {"parallel_read_safe": True}
