"""Placeholder of the study pages' number hook: it leaves every page as it is."""


def on_page_markdown(markdown, **kwargs):
    return markdown
