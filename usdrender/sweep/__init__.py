"""`usdrender sweep`: one render per combination of parameter values, in one process (one GL
context, one stage load, one compile per distinct shader), each variant in its own folder, with
sweep.json, a contact sheet, an HTML index and scores against a baseline variant."""
