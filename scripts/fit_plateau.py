"""How much the code fit's chamfer still falls at the end of find-fit scan's 300 steps, over every
fit folder in DIR (their log.csv): the case for stopping early on a plateau (issue 39).

    python scripts/fit_plateau.py DIR
"""
import glob, csv, statistics as st, sys
rel = []; rel2 = []
for f in glob.glob(sys.argv[1] + '/*/log.csv'):
    c = [float(r['chamfer']) for r in csv.DictReader(open(f))]
    z, a, b = st.mean(c[100:150]), st.mean(c[200:250]), st.mean(c[250:300])
    rel.append((a - b) / a * 100); rel2.append((z - a) / z * 100)
print(len(rel), "fits; the chamfer's fall from steps 201-250 to 251-300: mean %.1f %%, median %.1f, min %.1f, max %.1f" % (st.mean(rel), st.median(rel), min(rel), max(rel)))
print("from steps 101-150 to 201-250: mean %.1f %%" % st.mean(rel2))
